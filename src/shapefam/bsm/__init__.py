"""The Beta Shape Machine (thesis 3.3): a deep generative model of corresponded surface points.

* :class:`BetaShapeMachine` / :class:`BSMConfig` (``model``): the model, its learning by
  contrastive divergence, sampling and descriptors; ``save_model`` / ``load_model``.
* ``from_collection`` / :class:`CorrespondedShapes` (``data``): its training data from a fitted
  CRF collection model.
* ``synthesize`` (``synthesis``, ``assemble``): new meshes by part assembly with embedded
  deformation.
* :class:`JointModel` (``joint``): the CRF with the BSM as a surface prior (Eq. 3.5).
* ``IndependentBeta``, ``PCAGaussian`` (``baselines``): simpler models to compare with.

See docs/bsm.md.
"""
from shapefam.bsm.baselines import IndependentBeta, PCAGaussian
from shapefam.bsm.data import CorrespondedShapes, from_collection
from shapefam.bsm.joint import JointModel
from shapefam.bsm.model import BetaShapeMachine, BSMConfig, load_model, save_model
from shapefam.bsm.synthesis import synthesize

__all__ = ["BetaShapeMachine", "BSMConfig", "CorrespondedShapes", "IndependentBeta", "JointModel", "PCAGaussian",
           "from_collection", "load_model", "save_model", "synthesize"]

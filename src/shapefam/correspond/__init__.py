"""The probabilistic deformation model (thesis 3.2): part templates learned by mean-field inference
in a CRF, fuzzy point correspondences and segmentations of a collection, structural groups by
affinity propagation. See docs/correspond.md."""
from shapefam.correspond.collection import CollectionModel  # noqa: F401
from shapefam.correspond.meanfield import Factors  # noqa: F401
from shapefam.correspond.model import DeformationConfig, DeformationModel  # noqa: F401
from shapefam.correspond.samples import handcrafted_features, learned_features, sample_shape  # noqa: F401
from shapefam.correspond.transfer import collection_predictor, face_labels, graphcut_face_labels  # noqa: F401

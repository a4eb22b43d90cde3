"""Learned local shape descriptors (thesis 3.1): view sets, part-based registration, the view-pooling
network, contrastive training, scoring, and hand-crafted baselines. See docs/descriptors.md."""
from shapefam.descriptors.describe import PointDescriber, load_describer  # noqa: F401
from shapefam.descriptors.handcrafted import handcrafted_describer, handcrafted_descriptors  # noqa: F401
from shapefam.descriptors.registration import PartRegistration, register_parts, registration_predictor  # noqa: F401

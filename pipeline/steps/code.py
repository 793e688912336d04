"""Groups of stages modules that several steps run, for their `code=` declarations.

A step lists the modules it reaches (tests/test_import_layers.py checks it), so that editing one
makes `atcrf status` warn about exactly the steps that run it; the groups keep those lists short.
"""

from __future__ import annotations

# the detection model: CRF energy, inference and learning, C and loss by inner cross-validation (scored
# with stages.evaluation), the activity classifier, the baselines
MODEL = (
    "stages.activity",
    "stages.baselines",
    "stages.crf.energy",
    "stages.crf.graph",
    "stages.crf.inference",
    "stages.crf.inference_chain",
    "stages.crf.inference_mip",
    "stages.crf.learning",
    "stages.detection.examples",
    "stages.detection.model",
    "stages.detection.selection",
    "stages.evaluation",
    "stages.segments",
    "stages.session",
)
# segment features from frames (paper section 6)
FEATURES = (
    "stages.features.binning",
    "stages.features.frame",
    "stages.features.segment",
    "stages.features.stride",
    "stages.geometry",
)
# reading and writing session MCAPs at the nominal rate (a damaged one read as far as valid)
SESSION_IO = (
    "stages.fileio",
    "stages.mcap_chunk_writer",
    "stages.recovery",
    "stages.resample",
    "stages.salvage",
    "stages.session_mcap",
)
# anticipation (paper sections 4-5): the learnt model, the observed past, the methods, the online loop
ANTICIPATION = (
    "stages.anticipation",
    "stages.detection.label",
    "stages.resample",
    "stages.features.prefix",
    "stages.segmentation",  # the particles' online DP + moves of the past (stages.anticipation.particles)
    "stages.segments",
)

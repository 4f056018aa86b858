"""The pipeline: a trial and settings in, everything the writers need out.

- :mod:`.settings`: what a run is asked to do (:class:`Settings`, segments, joints), built once;
- :mod:`.labels`: marker selections and the axis resolved against a trial's labels;
- :mod:`.static`: a static trial as the reference configuration;
- :mod:`.selection`: a segment's markers, axis and reference configuration (:func:`select`);
- :mod:`.analysis`: the engine run over a trial (:func:`prepare`, :class:`TrialResult`);
- :mod:`.diagnostics`: what an analysis says about itself (rigidity, conditioning, gaps);
- :mod:`.naming`: TCPE names;
- :mod:`.bodies`: poses, reconstructed markers and landmarks, joints;
- :mod:`.table1`: the errors and Table 1 statistics of a trial and of a batch;
- :mod:`.products`: one trial's products, computed, ready for the writers.

It imports the engine, the kinematics and the readers' Trial, never the writers, the batch
layer or the doors (``tests/test_layers.py``). The names below are imported on first use, so
that :mod:`.defaults` loads alone.
"""

from ..system.lazy import lazy_names

__all__ = [
    "CLUSTER_SEGMENT",
    "DEFAULT_REFERENCE",
    "POSE_METHODS",
    "Analysis",
    "Joint",
    "Rigidity",
    "Segment",
    "Selection",
    "Settings",
    "TrialResult",
    "analyse_trial",
    "prepare",
    "prepare_segments",
    "reference_rigidity",
    "select",
    "split_tcpe_name",
    "tcpe_name",
    "tcpe_names",
]

#: The names imported on first use, and their modules.
_LAZY = {
    "Analysis": "analysis",
    "TrialResult": "analysis",
    "analyse_trial": "analysis",
    "prepare": "analysis",
    "prepare_segments": "analysis",
    "Rigidity": "diagnostics",
    "reference_rigidity": "diagnostics",
    "split_tcpe_name": "naming",
    "tcpe_name": "naming",
    "tcpe_names": "naming",
    "Selection": "selection",
    "select": "selection",
    "CLUSTER_SEGMENT": "settings",
    "DEFAULT_REFERENCE": "settings",
    "POSE_METHODS": "settings",
    "Joint": "settings",
    "Segment": "settings",
    "Settings": "settings",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals(), __all__)
del lazy_names

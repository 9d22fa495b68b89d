"""Gaits: the file format (``spec``), splines and inverse kinematics (``trajectory``), the
paper's gait design (``paper_design``), physically consistent gaits (``stride``, ``optimize``)
and the tracker's lookup table of one stride (``table``). Built-in gait files: ``builtin/``."""

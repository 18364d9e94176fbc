"""Data in and out of mgg: the released MultiGripperGrasp JSON files (import), ACRONYM-style
HDF5, plain ``.npz`` and a single grasp's MJCF scene (export)."""

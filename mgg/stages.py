"""The pipeline's stages as functions, each taking a config (a name, a TOML file or a
:class:`~mgg.config.Config`) and an output folder, as the commands of the same names run them:
``run`` (every stage and the statistics), ``generate``, ``label``, ``transfer``. Each returns a
:class:`~mgg.pipeline.run.RunResult`; an output folder is resumable."""

from mgg.api import generate, label, run, transfer

__all__ = ["generate", "label", "run", "transfer"]

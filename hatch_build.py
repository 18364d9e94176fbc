"""Build hook: the wheel carries the built-in data kept at the top level of the repository
(grippers/, objects/, configs/) as ``mgg/_data/``; an editable install does not copy them, it
reads them from the checkout (see mgg/paths.py)."""

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

DATA = ("grippers", "objects", "configs")


class BuiltinDataHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        if version == "standard":
            for name in DATA:
                build_data["force_include"][name] = f"mgg/_data/{name}"

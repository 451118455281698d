"""Old module paths of the flat layout (before the ``perception/``, ``extraction/``, ``sim/`` packages), kept
importable for one release: importing one emits a :class:`DeprecationWarning` naming the new home and gives a
module that serves the names of the new modules (see CHANGELOG.md)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
import warnings

#: old module → the modules that now hold its names (looked up in this order)
MOVED_MODULES: dict[str, tuple[str, ...]] = {
    "genhoi.extract": ("genhoi.extraction",),
    "genhoi.depth": ("genhoi.perception.depth", "genhoi.sim.depth"),
    "genhoi.hands": ("genhoi.perception.hands", "genhoi.sim.hands", "genhoi.perception.image"),
    "genhoi.keyframe": ("genhoi.perception.keyframe", "genhoi.perception.keyframe_offline"),
    "genhoi.visibility": ("genhoi.perception.visibility",),
    "genhoi.contacts": ("genhoi.perception.contacts",),
    "genhoi.sim_truth": ("genhoi.sim.truth",),
    "genhoi.sources.sim_demonstrator": ("genhoi.sim.demonstrator", "genhoi.sim.demonstration", "genhoi.sim.posture"),
    "genhoi.sources.motion_sim": ("genhoi.sim.motion",),
    "genhoi.sources.gait": ("genhoi.sim.gait",),
    "genhoi.sources.grasp_plan": ("genhoi.sim.grasp_plan",),
    "genhoi.sources.ground_truth": ("genhoi.sim.ground_truth",),
}


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old module names of :data:`MOVED_MODULES` (only those; everything else is left to the
    normal finders)."""

    def find_spec(self, fullname: str, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED_MODULES:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        targets = [importlib.import_module(name) for name in MOVED_MODULES[spec.name]]
        module = types.ModuleType(spec.name, f"Deprecated alias of {', '.join(MOVED_MODULES[spec.name])}.")
        public: list[str] = []
        for target in reversed(targets):  # the first target wins a shared name
            names = getattr(target, "__all__", [n for n in vars(target) if not n.startswith("_")])
            module.__dict__.update({name: getattr(target, name) for name in names})
            public = [*names, *[n for n in public if n not in names]]
        module.__dict__["__all__"] = sorted(set(public))

        def __getattr__(name: str):  # private names, e.g. tests of the old layout
            for target in targets:
                if hasattr(target, name):
                    return getattr(target, name)
            raise AttributeError(f"module {spec.name!r} has no attribute {name!r}")

        module.__dict__["__getattr__"] = __getattr__
        return module

    def exec_module(self, module: types.ModuleType) -> None:
        warnings.warn(
            f"{module.__name__} is deprecated: use {' / '.join(MOVED_MODULES[module.__name__])} "
            "(the old path goes in the next release)",
            DeprecationWarning,
            stacklevel=2,
        )


def install() -> None:
    """Adds the finder to ``sys.meta_path`` once (after the normal finders)."""
    if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.append(_MovedModuleFinder())


__all__ = ["MOVED_MODULES", "install"]

"""Every study module in studies/ is one that ``hsiopt reproduce`` runs."""

import importlib
import pkgutil
from pathlib import Path

import studies


def test_every_study_module_is_listed_for_reproduce():
    folder = Path(studies.__file__).parent
    modules = {m.name for m in pkgutil.iter_modules([str(folder)]) if not m.name.startswith("_")}
    with_main = {name for name in modules
                 if callable(getattr(importlib.import_module(f"studies.{name}"), "main", None))}
    assert with_main == set(studies.ALL_STUDIES)
    assert len(studies.ALL_STUDIES) == len(set(studies.ALL_STUDIES))

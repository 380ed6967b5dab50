"""Case files: a declarative TOML scene, parsed once and validated before any work."""
from parsph.case.case import Case
from parsph.case.loader import load_case, find_case, list_cases

__all__ = ["Case", "load_case", "find_case", "list_cases"]

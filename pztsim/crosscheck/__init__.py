"""The project's FMUs in the FMI Cross-Check layout, with references any importer can reproduce
(``pztsim export-cross-check DIR``; docs/other_tools.md "The FMI Cross-Check")."""

from .export import deviations, export_cross_check, simulate

__all__ = ["deviations", "export_cross_check", "simulate"]

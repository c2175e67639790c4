"""kitune.reports: what people read — tables, figures, PDF reports and the command line."""

__all__ = []

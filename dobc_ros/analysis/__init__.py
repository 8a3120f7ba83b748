"""Offline analyses that need optional extras (``pip install dobc_ros[analysis]``: casadi).

Nothing here is imported by :mod:`dobc_ros.core` or the nodes; casadi is imported
lazily (:func:`dobc_ros.analysis.symbolic.require_casadi`), so the package stays
importable without it.
"""

"""``falcon tune``: search sampler configurations on validation seeds for the least compute per env step that keeps
the reference's success (``command``), with Optuna (``search``), a paired constraint (``paired``), the search space
(``space``), the report (``report``) and ``--write`` (``record``)."""

from __future__ import annotations

"""The complete schema: importing this module registers every table on ``metadata``."""

from __future__ import annotations

from registry.base import Base
from registry.contexts import orm as _contexts
from registry.jobs import orm as _jobs
from registry.keys import orm as _keys
from registry.models import orm as _models
from registry.trials import orm as _trials

metadata = Base.metadata
TABLE_MODULES = (_models, _contexts, _trials, _jobs, _keys)

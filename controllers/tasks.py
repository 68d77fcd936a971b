"""Moved to :mod:`tasks` (the ``task`` config group's own package). This alias keeps configs and
scripts that name ``motorlab.controllers.tasks.CircleTask`` / ``WaypointTask`` working."""
from motorlab.tasks import *  # noqa: F401,F403

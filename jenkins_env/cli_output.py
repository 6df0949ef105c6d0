"""Moved: :mod:`jenkins_env.commands.output` and :mod:`jenkins_env.jsonable` (while the move lasts)."""

from jenkins_env.commands.output import add_json_flag, emit, fail, format_table  # noqa: F401
from jenkins_env.jsonable import to_jsonable  # noqa: F401

"""Reading /diagnostics: what a node reported, as a dict (from a live message or a bag's decoded one)."""
from __future__ import annotations


def status_values(status) -> dict[str, str]:
    """A diagnostic_msgs/DiagnosticStatus's key/value pairs as {key: value} (values are text, as sent)."""
    return {kv.key: kv.value for kv in status.values}

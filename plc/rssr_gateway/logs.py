"""Structured logging: one JSON object a line (for journald / log shippers) or plain text.

Call sites pass machine-readable fields with ``extra={"fields": {...}}``; both formats show them.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from typing import Any


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        entry: dict[str, Any] = {
            "time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname.lower(),
            "logger": record.name,
            "message": record.getMessage(),
        }
        fields = getattr(record, "fields", None)
        if isinstance(fields, dict):
            entry.update(fields)
        if record.exc_info:
            entry["exception"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str)


class TextFormatter(logging.Formatter):
    def __init__(self) -> None:
        super().__init__("%(asctime)s %(levelname)s %(name)s: %(message)s")

    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        fields = getattr(record, "fields", None)
        if isinstance(fields, dict) and fields:
            text += " " + " ".join(f"{k}={v}" for k, v in fields.items())
        return text


PACKAGE_LOGGER = "rssr_gateway"  # every module logs to logging.getLogger(__name__), below this one
# The libraries the gateway drives: their warnings and errors (a dropped connection, a bus
# error) go through the same handler and format, so a log shipper sees one format only.
LIBRARY_LOGGERS = ("pymodbus", "canopen", "can")


def configure(log_format: str = "json", level: str = "info") -> None:
    """Route every logger of the gateway package (workflow, Modbus server, encoder back ends:
    ``rssr_gateway.*``) to stderr in ``log_format`` at ``level``, and those of pymodbus,
    canopen and python-can at warning."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter() if log_format == "json" else TextFormatter())
    for name, logger_level in ((PACKAGE_LOGGER, level.upper()),
                               *((library, "WARNING") for library in LIBRARY_LOGGERS)):
        logger = logging.getLogger(name)
        logger.handlers[:] = [handler]
        logger.setLevel(logger_level)
        logger.propagate = False

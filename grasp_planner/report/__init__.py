"""The report's typed sections, the JSON report and its JSON Schema."""

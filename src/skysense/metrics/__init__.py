"""skysense.metrics (see DESIGN.md's subpackage table)."""

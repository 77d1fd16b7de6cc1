"""skysense.report (see DESIGN.md's subpackage table)."""

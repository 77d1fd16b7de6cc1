"""skysense.export (see DESIGN.md's subpackage table)."""

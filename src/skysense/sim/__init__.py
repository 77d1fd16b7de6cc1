"""skysense.sim (see DESIGN.md's subpackage table)."""

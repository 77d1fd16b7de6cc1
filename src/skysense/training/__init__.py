"""skysense.training (see DESIGN.md's subpackage table)."""

"""One module per ``skysense`` sub-command; each imports its heavy dependencies lazily."""

"""The public door for plugin authors: everything an interface or assistance plugin needs."""

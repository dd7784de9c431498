"""The `pivot` command line (`main.app`): each command parses its options, calls one library function and
prints the result; commands are imported only when they run (`lazy`)."""

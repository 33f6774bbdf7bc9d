"""The ``pedsem`` command-line tool."""

"""Control branch of AMPLIFY (inverse dynamics). Imports from ``amplify_wm``, never the reverse."""

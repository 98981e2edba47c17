"""Motion-conditioned video diffusion branch (AVDC-style). Imports from ``amplify_wm``, never the reverse."""

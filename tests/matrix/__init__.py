"""The feature x command matrix: five small spec families and their hand-written reference controllers."""

"""The one time limit of the tests: a safety net against a hung subprocess, never a verdict.

A test that runs a command waits for it at most :data:`SAFETY_NET_S`; a slow or
loaded machine makes the suite slower, never red.
"""

#: Seconds a test waits for a subprocess before giving up on it as hung.
SAFETY_NET_S = 3600

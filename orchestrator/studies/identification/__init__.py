"""Identification of the plant from recorded experiments (docs/identification.md): the
experiment design and its synthetic recordings (``design``), reading recordings (``data``), the
output-error fit (``fit``), its uncertainty (``uncertainty``), what it writes (``report``) and
the Monte Carlo check of its intervals (``coverage``)."""

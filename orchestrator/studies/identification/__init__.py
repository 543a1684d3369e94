"""Identification of the plant from recorded experiments (docs/identification.md): the
experiment design and its synthetic recordings (``design``), reading recordings (``data``), the
output-error fit (``fit``) and a fit from several starts (``starts``), its uncertainty
(``uncertainty``) and a parametric bootstrap of it (``bootstrap``), what it writes (``report``)
and the Monte Carlo check of its intervals (``coverage``)."""

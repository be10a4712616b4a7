"""The local web playground (``pendubot serve``)."""

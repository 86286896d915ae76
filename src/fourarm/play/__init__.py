"""A person in the loop (``fourarm play``) and exact replay (``fourarm replay``)."""

"""``huggiebot view``'s parts: what each bus message becomes in Rerun (``bridge``), the layout
the viewer opens with (``layout``), and where the data goes (``sinks``)."""

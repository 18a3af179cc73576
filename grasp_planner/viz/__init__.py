"""Pictures and tables: matplotlib figures, the HTML view, rich tables, progress."""

"""One module per panel of the dashboard; each defines a class built with a `PanelContext` that has `refresh(frame)`."""

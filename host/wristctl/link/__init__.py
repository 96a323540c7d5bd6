"""The serial link to the firmware: framing (frame.py), messages and parameters from the
protocol table (messages.py, params.py). Spec: protocol/README.md."""

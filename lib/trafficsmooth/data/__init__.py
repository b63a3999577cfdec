"""Data layer: the I-24 drives (reading, validation, catalogue, split), INRIX speeds, synthetic INRIX."""

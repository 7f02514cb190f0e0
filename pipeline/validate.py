"""``python -m pipeline.validate``: entry point of :mod:`pipeline.analysis.validation`."""

from pipeline.analysis.validation import main

if __name__ == "__main__":
    main()

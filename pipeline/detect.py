"""``python -m pipeline.detect``: entry point of :mod:`pipeline.analysis.change_app`."""

from pipeline.analysis.change_app import main

if __name__ == "__main__":
    main()

"""``python -m pipeline.train``: entry point of :mod:`pipeline.learning.app`."""

from pipeline.learning.app import main

if __name__ == "__main__":
    main()

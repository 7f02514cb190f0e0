"""``python -m pipeline.generate``: entry point of :mod:`pipeline.generation.app`."""

from pipeline.generation.app import main

if __name__ == "__main__":
    main()

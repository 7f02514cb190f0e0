"""``python -m pipeline.bench``: entry point of :mod:`pipeline.analysis.bench`."""

from pipeline.analysis.bench import main

if __name__ == "__main__":
    main()

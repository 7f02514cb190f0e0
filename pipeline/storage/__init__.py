"""The dataset on disk: Parquet schema with units, writers, readers, meta/info.json, atomic writes."""

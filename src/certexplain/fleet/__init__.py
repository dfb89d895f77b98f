"""Real logs at fleet scale: ROS bags in (`ingest`), columnar traces (Parquet), and replay of
recorded decisions under a changed envelope, locally or on a Dask cluster (`replay`).

rosbags, pyarrow and dask are optional (`certexplain[ros]`, `certexplain[fleet]`); each module
imports them where it needs them and says which extra to install when one is missing."""

# `mcap info` for a recording, in a few lines of PyPI mcap (the Go CLI is not on the test machine):
# `target/venv-mcap/bin/python tests/mcap/info.py FILE.mcap` (README, "Session recordings").
import sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    r = make_reader(f)
    s = r.get_summary()
    st = s.statistics
    print(f"library:   {r.get_header().library}")
    print(f"messages:  {st.message_count}")
    print(f"duration:  {(st.message_end_time - st.message_start_time) / 1e9:.3f} s")
    comp = {c.compression for c in s.chunk_indexes.values()} if isinstance(s.chunk_indexes, dict) else {c.compression for c in s.chunk_indexes}
    print(f"chunks:    {st.chunk_count} ({', '.join(sorted(comp))})")
    print("channels:")
    for cid, ch in sorted(s.channels.items()):
        sc = s.schemas[ch.schema_id]
        print(f"  ({cid}) {ch.topic:<14} {st.channel_message_counts.get(cid, 0):>5} msgs  : {sc.name} [{sc.encoding}]")

"""docs/protocol_vectors.json -> a C++ header for the firmware's host test (stdlib only)."""
import json
import sys

doc = json.load(open(sys.argv[1]))
print('// generated from docs/protocol_vectors.json by gen_vectors.py; do not edit')
print('#include <stdint.h>')
print('struct Vector { const char *name; const char *type; uint16_t seq; double f[12];')
print('                uint8_t nf; uint8_t wire[64]; uint8_t len; };')
print('static const Vector VECTORS[] = {')
for v in doc['frames']:
    fields = list(v['fields'].values())
    wire = bytes.fromhex(v['wire'])
    print(f'  {{"{v["name"]}", "{v["type"]}", {v["seq"]}, '
          f'{{{", ".join(repr(float(x)) for x in fields) or "0"}}}, {len(fields)}, '
          f'{{{", ".join(f"0x{b:02X}" for b in wire)}}}, {len(wire)}}},')
print('};')
print(f'static const int N_VECTORS = {len(doc["frames"])};')

"""The XDMF index: one Temporal collection of Polyvertex grids, one per output step.

The index is rewritten whole (atomically) after each step's HDF5 file is complete, so it
never names a step that is not on disk, even if the job is killed mid-write.
"""
import os
from xml.sax.saxutils import quoteattr

from parsph.output_fields import FIELDS
from parsph.io.runinfo import atomic_write_text

# dataset -> (XDMF AttributeType, components), from the field registry (position is the geometry)
ATTRIBUTES = {k: (f.shape.capitalize(), f.components) for k, f in FIELDS.items() if k != "position"}
_NUMBER = {"f8": ('Float', 8), "i8": ('Int', 8), "i4": ('Int', 4)}


class XdmfIndex:
    """Keeps the list of written steps and rewrites `<name>.xdmf`; rank 0 only.

    directory: output directory; name: case name; topology: path (relative to directory)
    of the file holding the `/connectivity` dataset (n, 1).
    """

    def __init__(self, directory, name, topology):
        self.directory, self.name, self.topology = str(directory), name, topology
        self.path = os.path.join(self.directory, f"{name}.xdmf")
        # (time, relative h5 path, n, {dataset: dtype str}, the file of its connectivity or None: topology)
        self.steps = []

    def add(self, t, h5path, n, dtypes, topology=None):
        self.steps.append((float(t), h5path, int(n), dict(dtypes), topology))
        self.write()

    def _item(self, h5, ds, n, comps, dtype):
        number, prec = _NUMBER[dtype]
        dims = f"{n}" if comps == 1 else f"{n} {comps}"
        return (f'<DataItem Dimensions="{dims}" NumberType="{number}" Precision="{prec}" '
                f'Format="HDF">{h5}:/{ds}</DataItem>')

    def xml(self):
        out = ['<?xml version="1.0"?>', '<Xdmf Version="3.0">', "<Domain>",
               '<Grid Name="particles" GridType="Collection" CollectionType="Temporal">']
        for k, (t, h5, n, dtypes, topology) in enumerate(self.steps):
            out.append(f'<Grid Name={quoteattr(f"step{k}")} GridType="Uniform">')
            out.append(f'<Time Value="{t!r}"/>')
            out.append(f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">')
            out.append(self._item(topology or self.topology, "connectivity", n, 1, "i8").replace(f'Dimensions="{n}"', f'Dimensions="{n} 1"'))
            out.append("</Topology>")
            out.append('<Geometry GeometryType="XYZ">')
            out.append(self._item(h5, "position", n, 3, "f8"))
            out.append("</Geometry>")
            for ds, (atype, comps) in ATTRIBUTES.items():
                if ds in dtypes:
                    out.append(f'<Attribute Name="{ds}" AttributeType="{atype}" Center="Node">')
                    out.append(self._item(h5, ds, n, comps, dtypes[ds]))
                    out.append("</Attribute>")
            out.append("</Grid>")
        out += ["</Grid>", "</Domain>", "</Xdmf>", ""]
        return "\n".join(out)

    def write(self):
        atomic_write_text(self.path, self.xml())

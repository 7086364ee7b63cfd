"""Every module of the package, imported by name (static imports: the package imports nothing
dynamically, tests/scene/test_security.py).  The fuzz worker imports this before hypothesis draws
its first case: hypothesis mixes literals of the local modules loaded at each draw into its
choices, so a worker that skips K cases and one that ran them (and so loaded the renderer) must
have loaded the same modules.  Not here: wgpu_illum.testing (the worker has loaded the fuzzer's
modules it runs before it draws, and nothing else of it is loaded while it runs; importing them
here would be an import cycle).  tests/testing/test_isolate.py checks that the list is complete."""

# ruff: noqa: F401
import wgpu_illum.bench
import wgpu_illum.bench.accuracy
import wgpu_illum.bench.coldstart
import wgpu_illum.bench.configs
import wgpu_illum.bench.contest
import wgpu_illum.bench.f16probe
import wgpu_illum.bench.floor
import wgpu_illum.bench.peers
import wgpu_illum.bench.plot
import wgpu_illum.bench.report
import wgpu_illum.bench.run
import wgpu_illum.bench.timing
import wgpu_illum.cli
import wgpu_illum.conform
import wgpu_illum.conform.autocheck
import wgpu_illum.conform.glref
import wgpu_illum.conform.hardcases
import wgpu_illum.conform.modelcheck
import wgpu_illum.conform.precision
import wgpu_illum.conform.report
import wgpu_illum.conform.suites
import wgpu_illum.core
import wgpu_illum.core.camera
import wgpu_illum.core.constants
import wgpu_illum.core.enums
import wgpu_illum.core.errors
import wgpu_illum.core.geometry
import wgpu_illum.core.layout
import wgpu_illum.core.paths
import wgpu_illum.core.texels
import wgpu_illum.core.text
import wgpu_illum.gpu
import wgpu_illum.gpu.bindings
import wgpu_illum.gpu.context
import wgpu_illum.gpu.displace
import wgpu_illum.gpu.passes
import wgpu_illum.gpu.pipelines
import wgpu_illum.gpu.points
import wgpu_illum.gpu.readback
import wgpu_illum.gpu.renderer
import wgpu_illum.gpu.resources
import wgpu_illum.gpu.shaders
import wgpu_illum.gpu.startup
import wgpu_illum.gpu.targets
import wgpu_illum.gpu.textures
import wgpu_illum.gpu.unrolled
import wgpu_illum.gpu.varyings
import wgpu_illum.images
import wgpu_illum.images.codec
import wgpu_illum.images.color
import wgpu_illum.images.read
import wgpu_illum.images.write
import wgpu_illum.mesh
import wgpu_illum.mesh.data
import wgpu_illum.mesh.gltf
import wgpu_illum.mesh.lightmap_uv
import wgpu_illum.mesh.loaders
import wgpu_illum.mesh.normals
import wgpu_illum.mesh.prescan
import wgpu_illum.mesh.primitives
import wgpu_illum.mesh.sidefiles
import wgpu_illum.mesh.unwrap_cache
import wgpu_illum.mesh.unwrap_run
import wgpu_illum.mesh.unwrap_worker
import wgpu_illum.plan
import wgpu_illum.plan.assets
import wgpu_illum.plan.auto
import wgpu_illum.plan.frame
import wgpu_illum.plan.maps
import wgpu_illum.reference
import wgpu_illum.reference.bounds
import wgpu_illum.reference.bump
import wgpu_illum.reference.cubemap
import wgpu_illum.reference.displace
import wgpu_illum.reference.image
import wgpu_illum.reference.lighting
import wgpu_illum.reference.raster
import wgpu_illum.reference.texture
import wgpu_illum.reference.uvmap
import wgpu_illum.scene
import wgpu_illum.scene.declaration
import wgpu_illum.scene.files
import wgpu_illum.scene.model
import wgpu_illum.scene.paths
import wgpu_illum.scene.read
import wgpu_illum.scene.schema
import wgpu_illum.scene.validate
import wgpu_illum.scene.values

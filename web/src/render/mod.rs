//! The wgpu side of the 3D view (egui `custom3d_wgpu` style): pipelines created once and kept
//! in egui's callback resources; each frame `prepare` draws the scene into an offscreen colour +
//! depth target (egui's render pass has no depth buffer), and `paint` composites it into the
//! egui pass. Works on WebGPU and on the WebGL2 fallback. The robot's meshes are not in the
//! per-frame mesh: they stay uploaded and are moved by their link matrices (`robot.rs`).

mod pipelines;
mod robot;

use crate::mesh::{Mesh, Vertex};
use crate::robot_mesh::RobotFrame;
use eframe::egui_wgpu::{self, wgpu};
use pipelines::{COLOR_FORMAT, DEPTH_FORMAT};
use std::sync::Arc;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
}

struct Target {
    size: [u32; 2],
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

/// GPU resources of the 3D view, created once (stored in the renderer's callback resources).
pub struct SceneGpu {
    opaque: wgpu::RenderPipeline,
    transparent: wgpu::RenderPipeline,
    composite: wgpu::RenderPipeline,
    composite_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    uniforms: wgpu::Buffer,
    uniform_bind_group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    robot: robot::RobotGpu,
    target: Option<Target>,
}

/// One frame's scene: triangles and the camera.
pub struct SceneFrame {
    pub mesh: Mesh,
    /// Index range of the opaque part; the rest is transparent.
    pub opaque_indices: u32,
    /// clip_from_world (wgpu depth convention), column-major.
    pub view_proj: [[f32; 4]; 4],
    /// Offscreen target size, physical pixels.
    pub size_px: [u32; 2],
    pub clear: [f64; 4],
    /// The robot's meshes and where its links are, once the meshes are loaded.
    pub robot: Option<RobotFrame>,
}
fn buffer(
    device: &wgpu::Device,
    label: &str,
    size: u64,
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
impl SceneGpu {
    /// Creates the pipelines; `target_format` is egui's.
    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> Self {
        let uniform_layout = pipelines::uniform_layout(device);
        let (opaque, transparent) = pipelines::scene(device, &uniform_layout);
        let robot = robot::RobotGpu::new(device, &uniform_layout);
        let (composite, composite_layout) = pipelines::composite(device, target_format);
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("vguide composite"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let uniforms = buffer(
            device,
            "vguide uniforms",
            std::mem::size_of::<Uniforms>() as u64,
            wgpu::BufferUsages::UNIFORM,
        );
        let uniform_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("vguide uniforms"),
            layout: &uniform_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        Self {
            opaque,
            transparent,
            composite,
            composite_layout,
            sampler,
            uniforms,
            uniform_bind_group,
            vertices: buffer(
                device,
                "vguide vertices",
                1 << 20,
                wgpu::BufferUsages::VERTEX,
            ),
            indices: buffer(device, "vguide indices", 1 << 19, wgpu::BufferUsages::INDEX),
            robot,
            target: None,
        }
    }
    fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d {
            width: size[0].max(1),
            height: size[1].max(1),
            depth_or_array_layers: 1,
        };
        let make = |format, usage, label| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: 1,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        let color_view = make(
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            "vguide scene colour",
        );
        let depth_view = make(
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            "vguide scene depth",
        );
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("vguide composite"),
            layout: &self.composite_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&color_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        self.target = Some(Target {
            size,
            color_view,
            depth_view,
            bind_group,
        });
    }

    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, mesh: &Mesh) {
        let vb = bytemuck::cast_slice::<Vertex, u8>(&mesh.vertices);
        let ib = bytemuck::cast_slice::<u32, u8>(&mesh.indices);
        if vb.len() as u64 > self.vertices.size() {
            self.vertices = buffer(
                device,
                "vguide vertices",
                (vb.len() as u64).next_power_of_two(),
                wgpu::BufferUsages::VERTEX,
            );
        }
        if ib.len() as u64 > self.indices.size() {
            self.indices = buffer(
                device,
                "vguide indices",
                (ib.len() as u64).next_power_of_two(),
                wgpu::BufferUsages::INDEX,
            );
        }
        if !vb.is_empty() {
            queue.write_buffer(&self.vertices, 0, vb);
        }
        if !ib.is_empty() {
            queue.write_buffer(&self.indices, 0, ib);
        }
    }
}

/// The paint callback of one frame.
pub struct SceneCallback {
    pub frame: Arc<SceneFrame>,
}

impl egui_wgpu::CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(gpu) = resources.get_mut::<SceneGpu>() else {
            return Vec::new();
        };
        let f = &self.frame;
        gpu.ensure_target(device, f.size_px);
        gpu.upload(device, queue, &f.mesh);
        gpu.robot.prepare(device, queue, f.robot.as_ref());
        let u = Uniforms {
            view_proj: f.view_proj,
            light_dir: [0.35, 0.45, 0.82, 0.0],
        };
        queue.write_buffer(&gpu.uniforms, 0, bytemuck::bytes_of(&u));
        let Some(target) = &gpu.target else {
            return Vec::new();
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("vguide scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &target.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: f.clear[0],
                        g: f.clear[1],
                        b: f.clear[2],
                        a: f.clear[3],
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        let total = f.mesh.indices.len() as u32;
        let scene = |pass: &mut wgpu::RenderPass<'_>| {
            pass.set_bind_group(0, &gpu.uniform_bind_group, &[]);
            pass.set_vertex_buffer(0, gpu.vertices.slice(..));
            pass.set_index_buffer(gpu.indices.slice(..), wgpu::IndexFormat::Uint32);
        };
        if f.opaque_indices > 0 {
            scene(&mut pass);
            pass.set_pipeline(&gpu.opaque);
            pass.draw_indexed(0..f.opaque_indices, 0, 0..1);
        }
        // Opaque too, before anything transparent is blended over it.
        gpu.robot.draw(&mut pass, &gpu.uniform_bind_group);
        if total > f.opaque_indices {
            scene(&mut pass);
            pass.set_pipeline(&gpu.transparent);
            pass.draw_indexed(f.opaque_indices..total, 0, 0..1);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<SceneGpu>() else {
            return;
        };
        let Some(target) = &gpu.target else { return };
        render_pass.set_pipeline(&gpu.composite);
        render_pass.set_bind_group(0, &target.bind_group, &[]);
        render_pass.draw(0..3, 0..1);
    }
}

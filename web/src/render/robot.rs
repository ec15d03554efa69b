//! The robot's visual meshes on the GPU (docs/robots.md "Meshes"). The mesh set is expanded
//! into flat-shaded vertices (`crate::robot_mesh::flat_vertices`) and uploaded into a static
//! vertex buffer once per set (its generation); each frame only the world_from_link matrices
//! (base + 7 links, 512 bytes) are written into a uniform buffer, and the vertex shader moves
//! each vertex by its link's matrix. Drawn in the opaque pass with the scene's uniforms and
//! lighting. WebGL2-safe: vertex attributes and a uniform buffer only (no storage buffers, no
//! push constants).

use super::pipelines;
use crate::robot_mesh::{LinkMatrices, MAX_LINKS, RobotFrame, RobotVertex, flat_vertices};
use eframe::egui_wgpu::wgpu;
use wgpu::util::DeviceExt;

/// The vertex shader (after `pipelines::SCENE_COMMON`): link frame → world → clip.
const ROBOT_VS: &str = r#"
struct Links { m: array<mat4x4<f32>, 8> };
@group(1) @binding(0) var<uniform> links: Links;

struct RobotIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec4<f32>,
    @location(2) color: vec4<f32>,
    @location(3) link: u32,
};

@vertex fn vs(v: RobotIn) -> VsOut {
    let world_from_link = links.m[min(v.link, 7u)];
    var o: VsOut;
    o.clip = u.view_proj * (world_from_link * vec4<f32>(v.pos, 1.0));
    o.normal = (world_from_link * vec4<f32>(v.normal.xyz, 0.0)).xyz;
    o.color = v.color;
    return o;
}
"#;

/// A mesh set on the GPU.
struct Uploaded {
    generation: u64,
    /// `None` when the set has no triangle to draw.
    vertices: Option<wgpu::Buffer>,
    count: u32,
}

/// The robot pipeline and its buffers, created once in `SceneGpu`.
pub struct RobotGpu {
    pipeline: wgpu::RenderPipeline,
    links: wgpu::Buffer,
    links_bind_group: wgpu::BindGroup,
    uploaded: Option<Uploaded>,
    /// This frame has a robot to draw.
    shown: bool,
}

impl RobotGpu {
    /// `uniform_layout` is the scene's (group 0).
    pub fn new(device: &wgpu::Device, uniform_layout: &wgpu::BindGroupLayout) -> Self {
        let links_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("vguide robot links"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let links = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("vguide robot links"),
            size: std::mem::size_of::<LinkMatrices>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let links_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("vguide robot links"),
            layout: &links_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: links.as_entire_binding(),
            }],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("vguide robot"),
            source: wgpu::ShaderSource::Wgsl(
                format!("{}{ROBOT_VS}", pipelines::SCENE_COMMON).into(),
            ),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("vguide robot"),
            bind_group_layouts: &[Some(uniform_layout), Some(&links_layout)],
            immediate_size: 0,
        });
        let attrs = wgpu::vertex_attr_array![
            0 => Float32x3, 1 => Snorm8x4, 2 => Unorm8x4, 3 => Uint32
        ];
        let vertices = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<RobotVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attrs,
        };
        let pipeline = pipelines::pipeline(
            device,
            &layout,
            &module,
            vertices,
            wgpu::BlendState::REPLACE,
            true,
        );
        debug_assert_eq!(MAX_LINKS, 8, "ROBOT_VS's array length");
        Self {
            pipeline,
            links,
            links_bind_group,
            uploaded: None,
            shown: false,
        }
    }

    /// Uploads the frame's mesh set if it is not the one on the GPU, and writes its link
    /// matrices. Without a robot this frame, nothing is drawn (the last set stays uploaded).
    pub fn prepare(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, f: Option<&RobotFrame>) {
        self.shown = f.is_some();
        let Some(f) = f else { return };
        let generation = f.meshes.generation;
        if self
            .uploaded
            .as_ref()
            .is_none_or(|u| u.generation != generation)
        {
            // Drop the old set first: two on the GPU at once could be 40+ MB.
            self.uploaded = None;
            let vertices = flat_vertices(&f.meshes.meshes);
            let buffer = (!vertices.is_empty()).then(|| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("vguide robot vertices"),
                    contents: bytemuck::cast_slice(&vertices),
                    usage: wgpu::BufferUsages::VERTEX,
                })
            });
            self.uploaded = Some(Uploaded {
                generation,
                vertices: buffer,
                count: vertices.len() as u32,
            });
        }
        queue.write_buffer(&self.links, 0, bytemuck::bytes_of(&f.links));
    }

    /// Draws the robot into the opaque pass; `uniforms` is the scene's group 0.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>, uniforms: &wgpu::BindGroup) {
        let Some(Uploaded {
            vertices: Some(vertices),
            count,
            ..
        }) = self.uploaded.as_ref().filter(|_| self.shown)
        else {
            return;
        };
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, uniforms, &[]);
        pass.set_bind_group(1, &self.links_bind_group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.draw(0..*count, 0..1);
    }
}

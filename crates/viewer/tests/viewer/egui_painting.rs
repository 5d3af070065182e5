//! The window's UI painter, egui-wgpu as patched in `vendor/egui-wgpu` (its shader's options
//! are pipeline constants there, not uniform branches), draws what egui asks for under each
//! option: a nearest-filtered image exactly, and a colour gradient dithered only when dithering
//! is on, by at most one level. Drawn through lavapipe into a texture and read back.

use eframe::egui_wgpu::{self, RendererOptions, ScreenDescriptor};
use egui::{Color32, ColorImage, Mesh, Pos2, Rect, Shape, TextureOptions};

const SIZE: u32 = 64;
/// The image's texels are drawn 8 x 8 pixels each, from the window's top-left corner.
const TEXELS: usize = 4;
const SCALE: usize = 8;
/// The gradient fills the rows below the image.
const GRADIENT_TOP: usize = 40;

fn texel(x: usize, y: usize) -> [u8; 4] {
    [
        (40 * x + 17) as u8,
        (50 * y + 3) as u8,
        (20 * (x + y) + 101) as u8,
        255,
    ]
}

/// The window's pixels, RGBA8 rows top-down, as egui-wgpu draws them under `options`.
fn paint(options: RendererOptions) -> Vec<u8> {
    let gpu = render::GpuContext::headless().expect("lavapipe: the GPU tests need an adapter");
    let (device, queue) = (&gpu.device, &gpu.queue);
    let format = wgpu::TextureFormat::Rgba8Unorm;
    let mut renderer = egui_wgpu::Renderer::new(device, format, options);

    let ctx = egui::Context::default();
    let pixels: Vec<Color32> = (0..TEXELS * TEXELS)
        .map(|i| {
            let [r, g, b, a] = texel(i % TEXELS, i / TEXELS);
            Color32::from_rgba_premultiplied(r, g, b, a)
        })
        .collect();
    let image = ColorImage::new([TEXELS, TEXELS], pixels);
    let texture = ctx.load_texture("texels", image, TextureOptions::NEAREST);
    let input = egui::RawInput {
        screen_rect: Some(Rect::from_min_size(Pos2::ZERO, egui::vec2(64.0, 64.0))),
        ..Default::default()
    };
    let mut output = ctx.run_ui(input, |ui| {
        let painter = ui.ctx().layer_painter(egui::LayerId::background());
        let side = (TEXELS * SCALE) as f32;
        painter.image(
            texture.id(),
            Rect::from_min_size(Pos2::ZERO, egui::vec2(side, side)),
            Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
            Color32::WHITE,
        );
        // Left to right from one grey to a slightly lighter one: values between 8-bit levels.
        let mut mesh = Mesh::default();
        let (top, bottom) = (GRADIENT_TOP as f32, SIZE as f32);
        let (dark, light) = (Color32::from_gray(60), Color32::from_gray(70));
        mesh.colored_vertex(Pos2::new(0.0, top), dark);
        mesh.colored_vertex(Pos2::new(64.0, top), light);
        mesh.colored_vertex(Pos2::new(0.0, bottom), dark);
        mesh.colored_vertex(Pos2::new(64.0, bottom), light);
        mesh.add_triangle(0, 1, 2);
        mesh.add_triangle(1, 3, 2);
        painter.add(Shape::mesh(mesh));
    });
    let primitives = ctx.tessellate(std::mem::take(&mut output.shapes), 1.0);
    let screen = ScreenDescriptor {
        size_in_pixels: [SIZE, SIZE],
        pixels_per_point: 1.0,
    };
    for (id, deltas) in output.textures_delta.set.drain() {
        for delta in deltas {
            renderer.update_texture(device, queue, id, &delta);
        }
    }

    output.textures_delta.clear();
    let target = render::readback::readable_target(device, "egui target", SIZE, SIZE, format);
    let view = target.create_view(&Default::default());
    let mut encoder = device.create_command_encoder(&Default::default());
    let commands = renderer.update_buffers(device, queue, &mut encoder, &primitives, &screen);
    {
        let mut pass = encoder
            .begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            })
            .forget_lifetime();
        renderer.render(&mut pass, &primitives, &screen);
    }
    queue.submit(commands.into_iter().chain([encoder.finish()]));
    let mut read = render::readback::read_textures(&gpu, &[&target], SIZE, SIZE, 4)
        .expect("the egui target reads back");
    assert_eq!(gpu.take_errors(), Vec::<String>::new(), "wgpu errors");
    read.remove(0)
}

fn pixel(image: &[u8], x: usize, y: usize) -> [u8; 4] {
    let i = (y * SIZE as usize + x) * 4;
    image[i..i + 4].try_into().expect("four bytes")
}

/// The gradient's rows, RGB only.
fn gradient(image: &[u8]) -> Vec<u8> {
    (GRADIENT_TOP..SIZE as usize)
        .flat_map(|y| (0..SIZE as usize).flat_map(move |x| pixel(image, x, y)[..3].to_vec()))
        .collect()
}

#[test]
fn the_patched_painter_draws_each_option_as_egui_asks() {
    let window = paint(RendererOptions::default());
    let undithered = paint(RendererOptions {
        dithering: false,
        ..Default::default()
    });
    let predictable = paint(RendererOptions::PREDICTABLE);

    for (name, image) in [
        ("the window's options", &window),
        ("dithering off", &undithered),
        ("predictable filtering (kittest)", &predictable),
    ] {
        for y in 0..TEXELS * SCALE {
            for x in 0..TEXELS * SCALE {
                assert_eq!(
                    pixel(image, x, y),
                    texel(x / SCALE, y / SCALE),
                    "{name}: the nearest-filtered image at pixel ({x}, {y})"
                );
            }
        }
    }

    // Software filtering changes nothing for a flat-textured mesh: no dithering in either.
    assert_eq!(gradient(&predictable), gradient(&undithered));
    let (dithered, plain) = (gradient(&window), gradient(&undithered));
    let changed = dithered.iter().zip(&plain).filter(|(a, b)| a != b).count();
    let largest = dithered
        .iter()
        .zip(&plain)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap_or(0);
    assert!(
        changed > plain.len() / 20,
        "dithering on moved only {changed} of {} gradient values",
        plain.len()
    );
    assert!(largest <= 1, "dithering moved a value by {largest} levels");
}

//! Benchmark of the live rig's JPEG work per 640x480 frame (one camera of
//! the synthetic stage showing the quadruped): MJPEG decoding with the
//! decoder vocap uses (`zune-jpeg` directly, `live::jpeg::decode_rgb`)
//! against the `image` crate's JPEG decoding (which wraps the same
//! decoder), `jpeg-decoder` at full size and reduced in the DCT domain
//! (1/2, 1/4: `--decode-scale`) against a full decode then box-filtered,
//! the standard-Huffman-table insertion, a whole MJPEG buffer
//! to frame (`frame_from_buffer`: insertion, payload copy, decoding), YUYV
//! to RGB, and the recorder's JPEG encoding of a YUYV camera's frame at
//! quality 90. At 30 fps a camera has 33 ms per frame; twenty cameras
//! share the machine's cores.
//!
//! Run: `cargo bench --bench jpeg`.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use image::RgbImage;
use std::hint::black_box;
use vocap::live::decode::reduce;
use vocap::live::jpeg::{
    decode_rgb, decode_rgb_scaled, encode_rgb, with_huffman_tables, yuyv_to_rgb,
};
use vocap::live::v4l::format::PixelFormat;
use vocap::live::v4l::frame_from_buffer;
use vocap::source::synthetic::creature::{Creature, CreatureKind};
use vocap::source::synthetic::render::Renderer;
use vocap::source::synthetic::stage::{StageConfig, stage_cameras};

/// `jpeg` without its DHT segments, as many UVC cameras send frames.
fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut pos = 2;
    loop {
        let marker = jpeg[pos + 1];
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[pos..]);
            return out;
        }
        let len = u16::from_be_bytes([jpeg[pos + 2], jpeg[pos + 3]]) as usize;
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[pos..pos + 2 + len]);
        }
        pos += 2 + len;
    }
}

/// The frame as a YUYV camera would send it (BT.601 limited range).
fn to_yuyv(img: &RgbImage) -> Vec<u8> {
    let mut out = Vec::with_capacity(img.as_raw().len() / 3 * 2);
    for row in img.rows() {
        let px: Vec<_> = row.collect();
        for pair in px.chunks(2) {
            let y = |p: &image::Rgb<u8>| {
                (16.0 + 0.257 * p[0] as f64 + 0.504 * p[1] as f64 + 0.098 * p[2] as f64) as u8
            };
            let p = pair[0];
            let u = 128.0 - 0.148 * p[0] as f64 - 0.291 * p[1] as f64 + 0.439 * p[2] as f64;
            let v = 128.0 + 0.439 * p[0] as f64 - 0.368 * p[1] as f64 - 0.071 * p[2] as f64;
            out.extend_from_slice(&[y(pair[0]), u as u8, y(pair[1]), v as u8]);
        }
    }
    out
}

fn bench_jpeg(c: &mut Criterion) {
    let renderer = Renderer::new(
        stage_cameras(&StageConfig::default()).expect("default stage"),
        1,
    );
    let pose = Creature::new(CreatureKind::Quadruped, 1.0)
        .expect("scale 1")
        .pose(1.0);
    let frame = renderer.render(0, &pose.bones, 7);
    let (w, h) = frame.dimensions();
    let jpeg = encode_rgb(&frame, 90).expect("encodes");
    let mjpeg = strip_dht(&jpeg);
    let yuyv = to_yuyv(&frame);
    eprintln!(
        "640x480 frame: JPEG q90 {} bytes ({:.1}:1 against YUYV)",
        jpeg.len(),
        yuyv.len() as f64 / jpeg.len() as f64
    );

    let mut group = c.benchmark_group("jpeg");
    group.throughput(Throughput::Elements(1));
    group.bench_function("decode_zune_640x480", |b| {
        b.iter(|| black_box(decode_rgb(black_box(&jpeg)).expect("decodes")))
    });
    group.bench_function("decode_image_crate_640x480", |b| {
        b.iter(|| {
            black_box(
                image::load_from_memory_with_format(black_box(&jpeg), image::ImageFormat::Jpeg)
                    .expect("decodes")
                    .to_rgb8(),
            )
        })
    });
    // Reduced decodes for `--decode-scale` (jpeg-decoder's scaled IDCT);
    // factor 1 is jpeg-decoder at full size, for its own baseline.
    for factor in [1u32, 2, 4] {
        let name = format!("decode_jpeg_decoder_1_{factor}_640x480");
        group.bench_function(name.as_str(), |b| {
            b.iter(|| {
                let mut d = jpeg_decoder::Decoder::new(black_box(jpeg.as_slice()));
                d.read_info().expect("header");
                d.scale((w / factor) as u16, (h / factor) as u16)
                    .expect("scales");
                black_box(d.decode().expect("decodes"))
            })
        });
    }
    group.bench_function("decode_scaled_1_2_640x480", |b| {
        b.iter(|| black_box(decode_rgb_scaled(black_box(&jpeg), 2).expect("decodes")))
    });
    group.bench_function("decode_zune_then_reduce_1_2_640x480", |b| {
        b.iter(|| black_box(reduce(&decode_rgb(black_box(&jpeg)).expect("decodes"), 2)))
    });
    group.bench_function("insert_huffman_tables_640x480", |b| {
        b.iter(|| black_box(with_huffman_tables(black_box(&mjpeg)).expect("valid").len()))
    });
    group.bench_function("mjpeg_buffer_to_frame_640x480", |b| {
        b.iter(|| {
            black_box(
                frame_from_buffer(PixelFormat::Mjpeg, w, h, 0, black_box(&mjpeg), 0, 0)
                    .expect("decodes"),
            )
        })
    });
    group.bench_function("yuyv_to_rgb_640x480", |b| {
        b.iter(|| black_box(yuyv_to_rgb(black_box(&yuyv), w, h, w as usize * 2).expect("sized")))
    });
    let rgb = yuyv_to_rgb(&yuyv, w, h, w as usize * 2).expect("sized");
    group.bench_function("encode_q90_640x480", |b| {
        b.iter(|| black_box(encode_rgb(black_box(&rgb), 90).expect("encodes")))
    });
    group.finish();
}

criterion_group!(benches, bench_jpeg);
criterion_main!(benches);

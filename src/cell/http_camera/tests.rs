//! The snapshot client against a tiny std server that answers canned bytes.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::thread::JoinHandle;

use super::*;
use crate::cell::CellError;

const TIMEOUT: Duration = Duration::from_secs(2);

fn png(width: u32, height: u32) -> Vec<u8> {
    let frame = GrayImage::from_fn(width, height, |u, v| image::Luma([(u * 10 + v) as u8]));
    let mut bytes = Vec::new();
    frame
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .unwrap();
    bytes
}

fn answer(status: &str, headers: &[&str], body: &[u8]) -> Vec<u8> {
    let mut bytes = format!("HTTP/1.1 {status}\r\n").into_bytes();
    for header in headers {
        bytes.extend_from_slice(format!("{header}\r\n").as_bytes());
    }
    bytes.extend_from_slice(b"\r\n");
    bytes.extend_from_slice(body);
    bytes
}

fn with_length(status: &str, kind: &str, body: &[u8]) -> Vec<u8> {
    let length = format!("Content-Length: {}", body.len());
    answer(status, &[kind, &length], body)
}

fn chunked(body: &[u8], chunk: usize) -> Vec<u8> {
    let mut encoded = Vec::new();
    for piece in body.chunks(chunk) {
        encoded.extend_from_slice(format!("{:x};ext=1\r\n", piece.len()).as_bytes());
        encoded.extend_from_slice(piece);
        encoded.extend_from_slice(b"\r\n");
    }
    encoded.extend_from_slice(b"0\r\nX-Trailer: 1\r\n\r\n");
    answer(
        "200 OK",
        &["Content-Type: image/png", "Transfer-Encoding: chunked"],
        &encoded,
    )
}

/// Answers one connection per canned answer, in order; hands back each request's head.
fn serve(answers: Vec<Vec<u8>>) -> (String, JoinHandle<Vec<String>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let handle = std::thread::spawn(move || {
        let mut requests = Vec::new();
        for bytes in answers {
            let (mut stream, _) = listener.accept().unwrap();
            let mut head = Vec::new();
            let mut byte = [0u8; 1];
            while !head.ends_with(b"\r\n\r\n") && stream.read(&mut byte).unwrap() == 1 {
                head.push(byte[0]);
            }
            requests.push(String::from_utf8(head).unwrap());
            stream.write_all(&bytes).unwrap();
        }
        requests
    });
    (base, handle)
}

#[test]
fn snapshot_urls_parse_into_host_port_and_path() {
    let url = SnapshotUrl::parse("http://127.0.0.1:8080/camera/0.png").unwrap();
    assert_eq!(
        (url.host.as_str(), url.port, url.path.as_str()),
        ("127.0.0.1", 8080, "/camera/0.png")
    );
    assert_eq!(url.host_header(), "127.0.0.1:8080");
    let url = SnapshotUrl::parse("HTTP://cam.local/snap.cgi?res=hi#top").unwrap();
    assert_eq!(
        (url.host.as_str(), url.port, url.path.as_str()),
        ("cam.local", 80, "/snap.cgi?res=hi")
    );
    assert_eq!(url.host_header(), "cam.local");
    let url = SnapshotUrl::parse("http://[::1]:81").unwrap();
    assert_eq!(
        (url.host.as_str(), url.port, url.path.as_str()),
        ("::1", 81, "/")
    );
    assert_eq!(url.host_header(), "[::1]:81");
    let url = SnapshotUrl::parse("http://cam?x=1").unwrap();
    assert_eq!(url.path, "/?x=1");
}

#[test]
fn bad_urls_say_what_is_wrong_and_what_is_accepted() {
    let message = |url: &str| SnapshotUrl::parse(url).unwrap_err().to_string();
    assert_eq!(
        message("https://cam/snap.png"),
        "camera URL \"https://cam/snap.png\": https needs TLS, which geoloop does not speak: \
         serve the snapshots over plain http (or through a local proxy); accepted: \
         http://host[:port]/path"
    );
    assert!(message("ftp://cam/x").contains("scheme \"ftp\" is not http"));
    assert!(message("cam/x.png").contains("no scheme"));
    assert!(message("http:///x.png").contains("no host"));
    assert!(message("http://cam:99999/x").contains("port \"99999\" is not a number 1..65535"));
    assert!(message("http://cam:/x").contains("port \"\" is not a number"));
    assert!(message("http://u:p@cam/x").contains("credentials"));
    assert!(message("http://[::1/x").contains("closing ]"));
    assert!(message("http://cam/a b.png").contains("percent-encode"));
    let error = SnapshotUrl::parse("https://cam/").unwrap_err();
    assert!(matches!(
        error.into_cell_error(0),
        CellError::InvalidRequest { .. }
    ));
}

#[test]
fn frames_come_by_content_length_chunked_or_to_the_end() {
    let frame = png(32, 24);
    let (base, server) = serve(vec![
        answer("200 OK", &["Content-Type: image/png"], b""),
        with_length("200 OK", "Content-Type: image/png", &frame),
        chunked(&frame, 100),
        answer("200 OK", &["Content-Type: image/png"], &frame),
    ]);
    let url = format!("{base}/camera/1.png");
    let mut camera = HttpCameraSource::open(&url, Some((32, 24)), TIMEOUT).unwrap();
    assert_eq!(camera.size_px(), (32, 24));
    let expected = image::load_from_memory(&frame).unwrap().to_luma8();
    for _ in 0..3 {
        assert_eq!(camera.capture().unwrap(), expected);
    }
    let requests = server.join().unwrap();
    assert!(
        requests[0].starts_with("HEAD /camera/1.png HTTP/1.1\r\n"),
        "{}",
        requests[0]
    );
    assert!(requests[1].starts_with("GET /camera/1.png HTTP/1.1\r\n"));
    let host = format!("Host: {}\r\n", base.trim_start_matches("http://"));
    assert!(requests.iter().all(|r| r.contains(&host)), "{requests:?}");
}

#[test]
fn a_camera_that_refuses_head_is_probed_with_one_get_whose_frame_gives_the_size() {
    let frame = png(16, 12);
    let (base, server) = serve(vec![
        with_length("405 Method Not Allowed", "Allow: GET", b""),
        with_length("200 OK", "Content-Type: image/png", &frame),
        with_length("200 OK", "Content-Type: image/png", &png(8, 8)),
    ]);
    let mut camera = HttpCameraSource::open(&format!("{base}/snap"), None, TIMEOUT).unwrap();
    assert_eq!(camera.size_px(), (16, 12));
    let error = camera.capture().unwrap_err();
    assert!(
        error
            .to_string()
            .ends_with("/snap is (8, 8) pixels, the camera's frames are (16, 12)"),
        "{error}"
    );
    assert!(error.into_cell_error(1).is_retryable());
    let requests = server.join().unwrap();
    assert_eq!(requests.len(), 3);
    assert!(requests[1].starts_with("GET /snap "));
}

#[test]
fn a_status_other_than_200_is_refused_with_what_the_camera_said() {
    let (base, _server) = serve(vec![
        answer("200 OK", &[], b""),
        with_length(
            "404 Not Found",
            "Content-Type: text/plain",
            b"no camera 7: this twin serves /camera/0.png, /camera/1.png\n",
        ),
        with_length("503 Service Unavailable", "Content-Type: text/plain", b""),
    ]);
    let mut camera =
        HttpCameraSource::open(&format!("{base}/camera/7.png"), Some((4, 4)), TIMEOUT).unwrap();
    let error = camera.capture().unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "camera {base}/camera/7.png answered HTTP 404 Not Found (no camera 7: this twin \
             serves /camera/0.png, /camera/1.png): a snapshot URL answers 200 with one frame"
        )
    );
    assert!(matches!(
        error.into_cell_error(7),
        CellError::InvalidRequest { .. }
    ));
    let error = camera.capture().unwrap_err();
    assert!(error.to_string().contains("HTTP 503"), "{error}");
    assert!(error.into_cell_error(7).is_retryable());
}

#[test]
fn bodies_that_are_not_frames_are_named() {
    let (base, _server) = serve(vec![
        answer("200 OK", &[], b""),
        with_length("200 OK", "Content-Type: text/html", b"<html>login</html>"),
        with_length(
            "200 OK",
            "Content-Type: image/gif",
            b"GIF89a\x04\x00\x04\x00",
        ),
        with_length(
            "200 OK",
            "Content-Type: image/jpeg",
            &[0xFF, 0xD8, 0xFF, 0xE0, 0, 0],
        ),
        answer("200 OK", &["Content-Length: 500"], b"\x89PNG short"),
        b"SSH-2.0-OpenSSH\r\n".to_vec(),
    ]);
    let mut camera = HttpCameraSource::open(&format!("{base}/x"), Some((4, 4)), TIMEOUT).unwrap();
    let error = camera.capture().unwrap_err().to_string();
    assert!(
        error.ends_with("is not an image; accepted: PNG, JPEG"),
        "{error}"
    );
    assert!(error.contains("starting \"<html>login</html>\""), "{error}");
    // A GIF is refused by name whatever decoders the `image` crate was built with.
    let error = camera.capture().unwrap_err();
    assert!(
        matches!(error, CameraError::UnsupportedFormat { .. }),
        "{error}"
    );
    assert!(
        error
            .to_string()
            .ends_with("delivers Gif frames; accepted: PNG, JPEG"),
        "{error}"
    );
    let error = camera.capture().unwrap_err().to_string();
    assert!(
        error.contains("the Jpeg frame (6 bytes) is not readable"),
        "{error}"
    );
    let error = camera.capture().unwrap_err().to_string();
    assert!(
        error.contains("before the 500 bytes of Content-Length"),
        "{error}"
    );
    let error = camera.capture().unwrap_err().to_string();
    assert!(error.contains("not an HTTP/1.x answer"), "{error}");
}

#[test]
fn jpeg_snapshots_decode_to_gray() {
    // A flat gray frame survives JPEG's quantisation to within a level or two.
    let frame = GrayImage::from_pixel(16, 8, image::Luma([120]));
    let mut jpeg = Vec::new();
    frame
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .unwrap();
    let (base, _server) = serve(vec![
        with_length("200 OK", "Content-Type: image/jpeg", b""),
        with_length("200 OK", "Content-Type: image/jpeg", &jpeg),
    ]);
    let mut camera =
        HttpCameraSource::open(&format!("{base}/snap.jpg"), Some((16, 8)), TIMEOUT).unwrap();
    let captured = camera.capture().unwrap();
    assert_eq!(captured.dimensions(), (16, 8));
    assert!(
        captured.pixels().all(|p| p.0[0].abs_diff(120) <= 2),
        "{captured:?}"
    );
}

#[test]
fn a_camera_that_does_not_answer_is_a_retry_and_a_refused_connection_too() {
    // Accepts and reads, never answers.
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let _silent = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().unwrap();
        let mut sink = [0u8; 256];
        while stream.read(&mut sink).is_ok_and(|n| n > 0) {}
    });
    let started = Instant::now();
    let error = HttpCameraSource::open(
        &format!("http://{addr}/x"),
        Some((4, 4)),
        Duration::from_millis(300),
    )
    .unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(2));
    assert_eq!(
        error.to_string(),
        format!("camera http://{addr}/x: HEAD: no complete answer within 0.3 s")
    );
    assert!(error.into_cell_error(0).is_retryable());

    let closed = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let error = HttpCameraSource::open(&format!("http://{closed}/x"), None, TIMEOUT).unwrap_err();
    assert!(
        error.to_string().starts_with(&format!(
            "camera http://{closed}/x: cannot connect to {closed}: "
        )),
        "{error}"
    );
    assert!(error.into_cell_error(0).is_retryable());
}

#[test]
fn a_head_answer_that_is_not_an_image_is_refused_at_open() {
    let (base, _server) = serve(vec![answer("200 OK", &["Content-Type: text/html"], b"")]);
    let error = HttpCameraSource::open(&format!("{base}/"), Some((4, 4)), TIMEOUT).unwrap_err();
    assert!(
        error
            .to_string()
            .ends_with("serves text/html, not an image: a snapshot URL answers image/png"),
        "{error}"
    );
}

//! Parquet page checksums. polars decodes a page without looking at its CRC, so a flipped byte
//! in a page of plain doubles reads as a different number, silently. Where the writer stored
//! CRCs (pyarrow with `write_page_checksum=True`, parquet-mr, arrow-rs), every page of the
//! columns a read projects is checked before anything of it is decoded; a column chunk whose
//! first page carries no CRC costs one page header.

use std::fs::File;
use std::io::{Cursor, Read, Seek, SeekFrom};
use std::path::Path;

use polars::prelude::FileMetadataRef;
use polars_parquet_format::PageHeader;
use polars_parquet_format::thrift::protocol::TCompactInputProtocol;

use crate::error::{Result, SessionError};

/// Bytes read first from a column chunk: enough for any page header the writers produce.
const HEADER_PROBE_BYTES: u64 = 4096;

/// Checks the CRC of every page of the columns `names` that has one; an error names the row
/// group, the column and the page that fail.
pub(crate) fn verify_page_checksums(
    path: &Path,
    handle: &File,
    metadata: &FileMetadataRef,
    names: &[String],
) -> Result<()> {
    let mut file = handle.try_clone().map_err(|e| unreadable(path, e))?;
    for (group_index, group) in metadata.row_groups.iter().enumerate() {
        for name in names {
            let Some(chunks) = group.columns_under_root_iter(name) else {
                continue;
            };
            for chunk in chunks {
                let range = chunk.byte_range();
                let place = ChunkPlace {
                    path,
                    column: name,
                    group: group_index + 1,
                };
                verify_chunk(&mut file, range.start, range.end - range.start, &place)?;
            }
        }
    }
    Ok(())
}

/// Where a column chunk is, for the message.
struct ChunkPlace<'a> {
    path: &'a Path,
    column: &'a str,
    /// 1-based.
    group: usize,
}

fn verify_chunk(file: &mut File, start: u64, length: u64, place: &ChunkPlace) -> Result<()> {
    let probe = read_range(file, start, length.min(HEADER_PROBE_BYTES), place.path)?;
    match read_header(&probe) {
        Some((header, _)) if header.crc.is_some() => {}
        // No CRC on the first page: the writer stored none. A header that does not parse is
        // left to the decoder, which names it.
        _ => return Ok(()),
    }
    let bytes = read_range(file, start, length, place.path)?;
    let mut offset = 0usize;
    let mut page = 1usize;
    while offset < bytes.len() {
        let Some((header, header_len)) = read_header(&bytes[offset..]) else {
            return Ok(());
        };
        let Ok(size) = usize::try_from(header.compressed_page_size) else {
            return Ok(());
        };
        let body_start = offset + header_len;
        let Some(body) = bytes.get(body_start..body_start + size) else {
            return Ok(());
        };
        if let Some(expected) = header.crc {
            // The format stores the CRC-32 of the page as written, as a signed 32-bit integer.
            if crc32fast::hash(body) != expected as u32 {
                return Err(SessionError::Parquet {
                    file: place.path.to_path_buf(),
                    message: format!(
                        "page {page} of column '{}' in row group {} fails its checksum: the file \
                         is damaged; copy it again from its source",
                        place.column, place.group
                    ),
                });
            }
        }
        offset = body_start + size;
        page += 1;
    }
    Ok(())
}

/// The page header at the start of `bytes` and its length in bytes.
fn read_header(bytes: &[u8]) -> Option<(PageHeader, usize)> {
    let mut cursor = Cursor::new(bytes);
    let mut protocol = TCompactInputProtocol::new(&mut cursor, bytes.len());
    let header = PageHeader::read_from_in_protocol(&mut protocol).ok()?;
    let length = usize::try_from(cursor.position()).ok()?;
    Some((header, length))
}

fn read_range(file: &mut File, start: u64, length: u64, path: &Path) -> Result<Vec<u8>> {
    let io = |e| unreadable(path, e);
    file.seek(SeekFrom::Start(start)).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(length).read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}

fn unreadable(path: &Path, source: std::io::Error) -> SessionError {
    SessionError::Unreadable {
        file: path.to_path_buf(),
        source,
    }
}

//! Screen geometry, shared by `update` (which needs page sizes) and `view`.

use ratatui::layout::Rect;

/// Below this width the list and the detail pane are stacked instead of side by side.
pub const SIDE_BY_SIDE_MIN_WIDTH: u16 = 76;

/// The areas of the screen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Areas {
    /// The title and status bar (top line).
    pub status: Rect,
    /// The message line under the status bar, when there is a message.
    pub message: Option<Rect>,
    /// The finds list (with its border).
    pub list: Rect,
    /// The detail pane (with its border).
    pub detail: Rect,
    /// The key hints or the search line (bottom line).
    pub footer: Rect,
    /// Whether list and detail are side by side.
    pub side_by_side: bool,
}

/// Split the screen.
pub fn areas(area: Rect, has_message: bool) -> Areas {
    let line = |y: u16| Rect::new(area.x, y, area.width, 1.min(area.height));
    let status = line(area.y);
    let mut top = area.y.saturating_add(1).min(area.bottom());
    let message = if has_message && area.height > 3 {
        top += 1;
        Some(line(area.y + 1))
    } else {
        None
    };
    let footer_y = area.bottom().saturating_sub(1).max(top);
    let footer = Rect::new(
        area.x,
        footer_y,
        area.width,
        u16::from(footer_y < area.bottom()),
    );
    let body = Rect::new(area.x, top, area.width, footer_y.saturating_sub(top));
    let side_by_side = area.width >= SIDE_BY_SIDE_MIN_WIDTH;
    let (list, detail) = if side_by_side {
        let list_w = (u32::from(area.width) * 58 / 100).max(44) as u16;
        let list_w = list_w.min(body.width);
        (
            Rect::new(body.x, body.y, list_w, body.height),
            Rect::new(body.x + list_w, body.y, body.width - list_w, body.height),
        )
    } else {
        let list_h = ((u32::from(body.height) * 45 / 100) as u16)
            .max(5)
            .min(body.height);
        (
            Rect::new(body.x, body.y, body.width, list_h),
            Rect::new(body.x, body.y + list_h, body.width, body.height - list_h),
        )
    };
    Areas {
        status,
        message,
        list,
        detail,
        footer,
        side_by_side,
    }
}

/// Number of find rows the list shows (inside the border, under the header).
pub fn list_rows(list: Rect) -> usize {
    usize::from(list.height.saturating_sub(3))
}

/// The detail pane's text area (inside the border).
pub fn detail_inner(detail: Rect) -> Rect {
    Rect::new(
        detail.x.saturating_add(1),
        detail.y.saturating_add(1),
        detail.width.saturating_sub(2),
        detail.height.saturating_sub(2),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eighty_by_twenty_four_side_by_side() {
        let a = areas(Rect::new(0, 0, 80, 24), false);
        assert!(a.side_by_side);
        assert_eq!(a.status, Rect::new(0, 0, 80, 1));
        assert_eq!(a.footer, Rect::new(0, 23, 80, 1));
        assert_eq!(a.list, Rect::new(0, 1, 46, 22));
        assert_eq!(a.detail, Rect::new(46, 1, 34, 22));
        assert_eq!(list_rows(a.list), 19);
        let m = areas(Rect::new(0, 0, 80, 24), true);
        assert_eq!(m.message, Some(Rect::new(0, 1, 80, 1)));
        assert_eq!(list_rows(m.list), 18);
    }

    #[test]
    fn narrow_terminals_stack() {
        let a = areas(Rect::new(0, 0, 60, 30), false);
        assert!(!a.side_by_side);
        assert_eq!(a.list.width, 60);
        assert_eq!(a.list.bottom(), a.detail.y);
        assert_eq!(a.detail.bottom(), a.footer.y);
    }

    #[test]
    fn tiny_terminals_do_not_underflow() {
        for (w, h) in [(0, 0), (1, 1), (10, 2), (80, 3)] {
            let a = areas(Rect::new(0, 0, w, h), true);
            assert!(a.list.bottom() <= h.max(1));
            let _ = list_rows(a.list);
            let _ = detail_inner(a.detail);
        }
    }
}

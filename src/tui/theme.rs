//! Colours and text styles.
//!
//! The theme works on dark and light terminals alike: it draws with the terminal's own
//! foreground and background, marks structure with modifiers (bold, reverse, dim) and uses
//! only a few ANSI colours that read on both (red for errors, magenta for warnings, green
//! for good news). With `NO_COLOR` every colour is dropped and only the modifiers remain.

use ratatui::style::{Color, Modifier, Style};

/// The styles the views draw with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Theme {
    color: bool,
}

impl Default for Theme {
    fn default() -> Self {
        Theme::new(false)
    }
}

impl Theme {
    /// A theme; `no_color` drops every colour and keeps the modifiers.
    pub fn new(no_color: bool) -> Theme {
        Theme { color: !no_color }
    }

    /// Whether the theme uses colours at all.
    pub fn has_color(self) -> bool {
        self.color
    }

    fn fg(self, color: Color) -> Style {
        if self.color {
            Style::new().fg(color)
        } else {
            Style::new()
        }
    }

    /// Plain text.
    pub fn normal(self) -> Style {
        Style::new()
    }

    /// The title and status bar.
    pub fn status_bar(self) -> Style {
        Style::new().add_modifier(Modifier::REVERSED)
    }

    /// Emphasised text (titles, the find's inventory number, keys in hints).
    pub fn strong(self) -> Style {
        Style::new().add_modifier(Modifier::BOLD)
    }

    /// Secondary text (field labels, hints, placeholders).
    pub fn dim(self) -> Style {
        Style::new().add_modifier(Modifier::DIM)
    }

    /// The column headers of the finds list.
    pub fn header(self) -> Style {
        Style::new().add_modifier(Modifier::BOLD | Modifier::UNDERLINED)
    }

    /// The selected row of the list when the list has the focus.
    pub fn selected(self) -> Style {
        Style::new().add_modifier(Modifier::REVERSED | Modifier::BOLD)
    }

    /// The selected row of the list when the detail pane has the focus.
    pub fn selected_unfocused(self) -> Style {
        Style::new().add_modifier(Modifier::REVERSED)
    }

    /// The border of the focused pane.
    pub fn border_focused(self) -> Style {
        Style::new().add_modifier(Modifier::BOLD)
    }

    /// The border of a pane without the focus.
    pub fn border(self) -> Style {
        Style::new()
    }

    /// Something the archivist should check (guessed units, an open surface).
    pub fn warning(self) -> Style {
        self.fg(Color::Magenta).add_modifier(Modifier::BOLD)
    }

    /// A failure (a failed query, a failed job).
    pub fn error(self) -> Style {
        self.fg(Color::Red).add_modifier(Modifier::BOLD)
    }

    /// An error message in the status bar.
    pub fn error_bar(self) -> Style {
        if self.color {
            Style::new()
                .fg(Color::White)
                .bg(Color::Red)
                .add_modifier(Modifier::BOLD)
        } else {
            Style::new().add_modifier(Modifier::REVERSED | Modifier::BOLD)
        }
    }

    /// An informational message in the status bar.
    pub fn info_bar(self) -> Style {
        Style::new().add_modifier(Modifier::BOLD)
    }

    /// A good state (watertight, measured).
    pub fn good(self) -> Style {
        self.fg(Color::Green)
    }

    /// The search line.
    pub fn search(self) -> Style {
        Style::new().add_modifier(Modifier::BOLD)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_color_keeps_only_modifiers() {
        let t = Theme::new(true);
        for s in [
            t.warning(),
            t.error(),
            t.error_bar(),
            t.good(),
            t.selected(),
        ] {
            assert_eq!(s.fg, None);
            assert_eq!(s.bg, None);
        }
        assert!(t.warning().add_modifier.contains(Modifier::BOLD));
        assert!(Theme::new(false).warning().fg.is_some());
    }
}
